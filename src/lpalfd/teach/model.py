"""Compatibility name: the saved model of ``lpalfd fit`` is
:class:`lpalfd.transfer.model.TransferModel` (``TeachModel`` is the same class)."""

from lpalfd.transfer.model import MODEL_FORMAT, MODEL_VERSION, TransferModel

TeachModel = TransferModel

__all__ = ["MODEL_FORMAT", "MODEL_VERSION", "TeachModel"]
