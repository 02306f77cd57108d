import sys

from mjconsensus.cli import main

if __name__ == "__main__":  # also when multiprocessing spawns a worker from `python -m mjconsensus`
    sys.exit(main())
