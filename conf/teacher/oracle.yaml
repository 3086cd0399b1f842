# B-Pref teacher preset (see pref_torchrl.teachers.TEACHER_PRESETS); add knobs to override
preset: oracle
