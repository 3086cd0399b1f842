# MetaWorld v3 MT1 drawer-close: push an open drawer shut; success = max of info["success"] over an episode
name: metaworld
task: drawer-close-v3
max_episode_steps: 500
render: false
