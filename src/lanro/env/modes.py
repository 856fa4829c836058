"""The four instruction modes of the paper and the object properties each one varies."""

from __future__ import annotations

from enum import StrEnum


class Mode(StrEnum):
    """An instruction mode: which object properties vary between objects and appear in sentences."""

    DEFAULT = "default"
    COLOR = "color"
    SHAPE = "shape"
    COLORSHAPE = "colorshape"

    @classmethod
    def parse(cls, value: str | Mode) -> Mode:
        """The mode named by ``value`` (case-insensitive); a ValueError lists the valid names."""
        if isinstance(value, Mode):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            valid = ", ".join(m.value for m in cls)
            raise ValueError(f"unknown mode {value!r}: choose one of {valid}") from None

    @property
    def varies_colour(self) -> bool:
        """Whether objects take all nine colours (Color modes) rather than the three base colours."""
        return self in (Mode.COLOR, Mode.COLORSHAPE)

    @property
    def varies_shape(self) -> bool:
        """Whether objects take all three shapes (Shape modes) rather than only the cube."""
        return self in (Mode.SHAPE, Mode.COLORSHAPE)

    @property
    def title(self) -> str:
        """The mode's suffix in the paper's environment ids (``""`` for Default)."""
        return {"default": "", "color": "Color", "shape": "Shape", "colorshape": "ColorShape"}[self.value]
