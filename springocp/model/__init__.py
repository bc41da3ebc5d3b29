"""Model layer: Pinocchio multibody models and reusable physical elements, as CasADi functions.

Knows Pinocchio and CasADi, never YAML: builders take plain Python values.
"""

from springocp.model.robot import ChainBody, ChainFrame, ChainJoint, Robot, revolute_model

__all__ = ["ChainBody", "ChainFrame", "ChainJoint", "Robot", "revolute_model"]
