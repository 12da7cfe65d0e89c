from quadrobust.cli import main

main()
