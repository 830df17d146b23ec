"""Model backends behind one interface (:class:`quarc.models.base.Model`)."""

from quarc.models.base import Capabilities, Completion, GenerationParams, Message, Model, ModelError

__all__ = ["Capabilities", "Completion", "GenerationParams", "Message", "Model", "ModelError"]
