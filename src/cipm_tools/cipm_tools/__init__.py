"""cipm_tools: runner, recorder, bag I/O, report, experiment, offline pipeline and figures."""
