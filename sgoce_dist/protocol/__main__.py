"""``python -m sgoce_dist.protocol``: the field table of docs/runtime.md."""

from ..schema import markdown
from .messages import FIELD_TABLES

print(markdown(FIELD_TABLES), end="")
