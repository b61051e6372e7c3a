"""`make bench`: run every benchmark of `station.benchmarks.suite`, or those named."""

import sys

from station.benchmarks.suite import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
