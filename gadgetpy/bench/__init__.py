"""Benchmarks that measure what gadgetpy's accuracy knobs buy and cost.

``gadgetpy bench accuracy`` (:func:`gadgetpy.bench.accuracy.accuracy_command`) and the
library function :func:`gadgetpy.bench.accuracy.run_accuracy` sweep one knob at a time on
fixed scenes against reference solutions and write one CSV and one PNG per sweep plus
the report docs/accuracy_cost.md (:func:`gadgetpy.bench.accuracy.write_report`).
"""
