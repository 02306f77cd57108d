from mjconsensus.cli import entry

if __name__ == "__main__":  # also when multiprocessing spawns a worker from `python -m mjconsensus`
    entry()
