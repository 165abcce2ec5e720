"""The lexical layer of a URDF: bounded markup, and numbers as urdfdom reads them.

:class:`BoundedTreeBuilder` is the element-tree builder of
:func:`snake_pin.urdf.parse_urdf_xml`: it refuses, while the text is parsed and before
Pinocchio sees it, the shapes that make Pinocchio's parser (urdfdom on tinyxml2)
super-linear. tinyxml2 checks every attribute of an element against the element's
earlier ones, so n attributes on one tag cost O(n^2): 0.69 s for 10,000, 2.7 s for 20,000,
hours for the 900,000 that fit in 10 MB. Hence at most ``MAX_URDF_ATTRIBUTES_PER_TAG``
attributes per element and ``MAX_URDF_ATTRIBUTES`` in all, names, attribute values and
text nodes of at most ``MAX_URDF_STRING_CHARS`` characters, and at most
``MAX_URDF_NAMES`` distinct tag and attribute names (every XML namespace in use becomes
one more attribute of the root once the tree is serialised for Pinocchio, so they count
against the root's attributes too).

:func:`urdf_number` is the one reader of every number in a URDF, the standard elements
(:mod:`snake_pin.urdf_chain`) and snake_pin's own ``<viscous_friction>``
(:func:`snake_pin.urdf.read_friction`) alike: what it accepts, urdfdom reads as the same
value.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

from .errors import SnakePinError, URDFError

__all__ = [
    "MAX_URDF_ATTRIBUTES_PER_TAG",
    "MAX_URDF_ATTRIBUTES",
    "MAX_URDF_STRING_CHARS",
    "MAX_URDF_NAMES",
    "BoundedTreeBuilder",
    "urdf_number",
]

#: Most attributes on one element (real URDFs have at most 12; ``<inertia>`` has 6).
MAX_URDF_ATTRIBUTES_PER_TAG = 64
#: Most attributes in a URDF: two per tag at ``MAX_URDF_TAGS`` (real URDFs have fewer
#: than two per element; a 1000-link snake about 30,000 in all).
MAX_URDF_ATTRIBUTES = 400_000
#: Longest tag or attribute name, attribute value and text node [characters].
MAX_URDF_STRING_CHARS = 65_536
#: Most distinct tag and attribute names (with their namespace) in a URDF.
MAX_URDF_NAMES = 4_096

# A decimal number as urdfdom reads it (istringstream >> double): no inf, nan, hex,
# underscores or Unicode digits, all of which Python's float() would take.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def _short(text: str, limit: int = 60) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "...")


def _clip(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[:limit] + "..."


def _fail(error: type[SnakePinError], message: str, name: str) -> SnakePinError:
    return error(message, name=name) if issubclass(error, URDFError) else error(message)


def urdf_number(
    text: str | None, what: str, name: str, error: type[SnakePinError] = URDFError
) -> float:
    """A scalar attribute, read as urdfdom reads it: leading blanks allowed, nothing after.

    Args:
        text: The attribute's value (None when it is missing).
        what: What it is, for the message (e.g. ``"link 'a' mass value"``).
        name: The offending element's name (``error.name`` of a :class:`URDFError`).
        error: The exception class to raise (a :class:`URDFError` subclass takes ``name``).

    Returns:
        The finite value, in the attribute's unit.

    Raises:
        error: The value is missing, not a plain decimal number (``inf``, ``nan``, hex,
            ``1_0``, Unicode digits, trailing blanks) or out of the range of a float.
    """
    if text is None:
        raise _fail(error, f"{what}: missing", name)
    stripped = text.lstrip(" \t\n\r")
    if not _NUMBER.fullmatch(stripped):
        raise _fail(error, f"{what}: {_short(text)} is not a decimal number", name)
    value = float(stripped)
    if not math.isfinite(value):
        raise _fail(error, f"{what}: {_short(text)} is out of the range of a float", name)
    return value


class BoundedTreeBuilder(ET.TreeBuilder):
    """An ElementTree builder that refuses oversized markup as it is parsed.

    Raises :class:`URDFError` (``name`` = the source) from within the parse, at the
    first element or text node past a bound (see the module docstring), so an
    oversized document never becomes a tree.

    Args:
        source: Where the document came from, for messages.
    """

    def __init__(self, source: str = "<string>") -> None:
        super().__init__()
        self._source = source
        self._attributes = 0
        self._root_attributes = -1  # until the root starts
        self._names: set[str] = set()
        self._namespaces: set[str] = set()
        self._text = 0  # characters of the current text node

    def _refuse(self, message: str) -> URDFError:
        return URDFError(f"{self._source}: {message}", name=self._source)

    def _name(self, name: str) -> None:
        if name in self._names:
            return
        if len(name) > MAX_URDF_STRING_CHARS:
            raise self._refuse(
                f"a tag or attribute name is {len(name)} characters long, above the limit "
                f"of {MAX_URDF_STRING_CHARS}"
            )
        self._names.add(name)
        if len(self._names) > MAX_URDF_NAMES:
            raise self._refuse(
                f"more than {MAX_URDF_NAMES} distinct tag and attribute names, above the limit"
            )
        if name.startswith("{"):
            self._namespaces.add(name[1 : name.find("}")])
            if self._root_attributes + len(self._namespaces) > MAX_URDF_ATTRIBUTES_PER_TAG:
                raise self._refuse(
                    f"{len(self._namespaces)} XML namespaces and {self._root_attributes} "
                    "attributes of the root: once serialised, the root declares every "
                    f"namespace, above the limit of {MAX_URDF_ATTRIBUTES_PER_TAG} "
                    "attributes per element"
                )

    def start(self, tag: str, attrs: dict[str, str]) -> ET.Element:
        """Check an element's tag and attributes, then build it."""
        self._text = 0
        n = len(attrs)
        if self._root_attributes < 0:
            self._root_attributes = n
        if n > MAX_URDF_ATTRIBUTES_PER_TAG:
            raise self._refuse(
                f"element <{_clip(tag)}> has {n} attributes, above the limit of "
                f"{MAX_URDF_ATTRIBUTES_PER_TAG} per element"
            )
        self._attributes += n
        if self._attributes > MAX_URDF_ATTRIBUTES:
            raise self._refuse(
                f"more than {MAX_URDF_ATTRIBUTES} attributes in all, above the limit"
            )
        self._name(tag)
        for key, value in attrs.items():
            self._name(key)
            if len(value) > MAX_URDF_STRING_CHARS:
                raise self._refuse(
                    f"attribute {_short(key)} of <{_clip(tag)}> is {len(value)} "
                    f"characters long, above the limit of {MAX_URDF_STRING_CHARS}"
                )
        return super().start(tag, attrs)

    def data(self, data: str) -> None:
        """Count the characters of the current text node, then keep them."""
        self._text += len(data)
        if self._text > MAX_URDF_STRING_CHARS:
            raise self._refuse(
                f"a text node is more than {MAX_URDF_STRING_CHARS} characters long, above the limit"
            )
        super().data(data)

    def end(self, tag: str) -> ET.Element:
        """Close an element (its text node ends)."""
        self._text = 0
        return super().end(tag)
