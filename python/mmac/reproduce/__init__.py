"""The reproduction app, ``mmac reproduce``: runs the paper's experiments (:mod:`.run`),
writes the report (:mod:`.report`, :mod:`.report_robustness`) beside the figures."""

from .run import FORMATS, STEPS, Reproduction, reproduce

__all__ = ["FORMATS", "STEPS", "Reproduction", "reproduce"]
