"""mmac with the rest of the scientific Python stack: python-control systems in and time
responses out (:mod:`.pycontrol`), labelled arrays out (:mod:`.labelled`). Each needs its
optional package and says so when it is missing."""

from .pycontrol import CompanionForm, companion_form, poles_to_theta, to_control

__all__ = ["CompanionForm", "companion_form", "poles_to_theta", "to_control"]
