"""The controller in Python: dock_controller's laws, rate estimator, capture sequence
(rate and swing) and ControllerCore as they were before issue 20 compiled them.

The oracle of tests/unit/test_controller_kernel.py: the same logic and arithmetic,
written with numpy and plain floats, that dock_controller.controller_kernel now runs
compiled on packed arrays (as tests/reference/python_devices.py is for the devices).
"""
