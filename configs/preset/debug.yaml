# @package _global_
# preset=debug shrinks any run to a smoke test (seconds to a minute on 2 cores). Its values live one
# section per file, preset_section/<section>/debug.yaml, and each command composes the files of the
# sections its schema has (configs/<command>.yaml), so no command gets a section it does not read.
# Job keys of single commands are shrunk by preset_<command>/debug.yaml (reference, bench_*).
