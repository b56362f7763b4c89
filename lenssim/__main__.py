from lenssim.cli import entry

entry()
