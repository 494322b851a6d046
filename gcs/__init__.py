"""Operator tooling around the SITL and the companion: scripted flights, logs, reports."""
