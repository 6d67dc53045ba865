"""AAPD's peers (docs/design.md §5 "Detectors"), behind one protocol."""
