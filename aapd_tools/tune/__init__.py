"""`aapd tune`: search the model's parameters with Optuna on training seeds only.

`space` holds the knobs (the paper's granularity), `trial` scores one config on a seed
set, `search` runs the study (seeded TPE, a journal file so an interrupted tune
resumes), evaluates the winner once on held-out seeds and writes the config TOML and the
tuning report.
"""
