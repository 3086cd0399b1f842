# B-Pref teacher preset (see pref_torchrl.teachers.TEACHER_PRESETS); add knobs to override
preset: stoc
# exactly equal returns are answered "equal" (B-Pref's own teachers prefer seg_0: teacher.ties=first)
ties: equal
