# MetaWorld v3 MT1 task; success = max of info["success"] over an episode
name: metaworld
task: button-press-v3
max_episode_steps: 500
render: false
