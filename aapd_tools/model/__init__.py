"""The AAPD model: paratopes, matching specificity, population dynamics, repertoires,
diagnosis and metrics. Knows nothing of bags or the simulator: it reads telemetry tables.
"""
