from glareguard.cli.app import main

main()
