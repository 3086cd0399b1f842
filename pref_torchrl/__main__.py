from pref_torchrl.cli import main

main()
