"""Observables, phase classification, figures and reports from spvmpi run folders."""
