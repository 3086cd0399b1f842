# A person at the browser: each query is shown in the local web labeler (pref_torchrl.labeler).
#   python -m pref_torchrl teacher=human                  # then open http://127.0.0.1:8765/
#   python -m pref_torchrl teacher=human teacher.port=9000 teacher.host=0.0.0.0   # other port / reachable from elsewhere
# Answers go to <run dir>/preferences.jsonl before the page says "saved"; resume=true continues at
# the next unanswered query. CartPole and MetaWorld (rendered from each step's recorded scene;
# with no display, OSMesa: apt-get install libosmesa6).
preset: human
host: 127.0.0.1
port: 8765
timeout: null         # seconds to wait for each answer; null: for ever
render_stride: null   # draw every n-th step; null: 2 (CartPole), 5 (MetaWorld)
render_width: null    # pixels; null: 300 (CartPole), 128 (MetaWorld: software rendering is slow)
