# A saved preference log as the teacher: rerun an experiment without asking again.
#   python -m pref_torchrl teacher=replay teacher.path=outputs/2026-12-16/10-00-00/preferences.jsonl
# Same seed and settings ask the same pairs; a pair the log never saw is an error (missing: skip skips it).
preset: replay
path: ???
missing: error
