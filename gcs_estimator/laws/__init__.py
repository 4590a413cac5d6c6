"""Adaptive control laws of the paper, one module per equation group (see docs/architecture.md).

inertia.py (eqs. 10–11), mass.py (eqs. 12–13), wind.py (eqs. 14–21), excitation.py, projection.py,
filtered_regressor.py. Import the module you need (``from gcs_estimator.laws import mass``); this
package file imports nothing so that each law loads on its own.
"""
