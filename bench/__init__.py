"""`make bench` (`python -m bench [NAME ...]`): the entry to the benchmarks, which live in
`station.benchmarks` (`station.benchmarks.suite` lists them); figures, never pass/fail."""
