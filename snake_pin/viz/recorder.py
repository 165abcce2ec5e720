"""A server-less meshcat window: records meshcat commands in memory instead of sending them.

:class:`OfflineWindow` stands in for meshcat's ``ViewerWindow`` so that a
``meshcat.Visualizer`` (and Pinocchio's ``MeshcatVisualizer`` on top of it)
can build a scene with no server process, socket or port; the recorded
commands are what :func:`snake_pin.viz.export_html` embeds in its page.
"""

from __future__ import annotations

import numpy as np

from ..errors import SnakePinError
from .scene import _import_meshcat

__all__ = ["OfflineWindow", "offline_visualizer"]


class _Node:
    __slots__ = ("children", "object", "properties", "transform", "animation")

    def __init__(self) -> None:
        self.children: dict[str, _Node] = {}
        self.object: dict | None = None
        self.properties: list[dict] = []
        self.transform: dict | None = None
        self.animation: dict | None = None

    def walk(self):
        yield self
        for child in self.children.values():
            yield from child.walk()


def _split(path: str) -> list[str]:
    return [p for p in path.split("/") if p]


class OfflineWindow:
    """A meshcat window that records the scene in memory instead of sending it to a server.

    It stands in for ``meshcat.visualizer.ViewerWindow``: wrap it in
    ``meshcat.Visualizer(window=OfflineWindow())`` (or call
    :func:`offline_visualizer`) and every ``set_object``, ``set_transform``,
    ``set_property``, ``set_animation`` and ``delete`` is kept in a scene tree,
    exactly as the meshcat server keeps it, so that :meth:`get_scene` (hence
    ``Visualizer.static_html()``) returns a self-contained page. No process,
    socket or port is involved.

    Attributes:
        web_url: Always None (there is no server to browse to).
    """

    web_url = None
    zmq_url = None
    server_proc = None

    def __init__(self):
        self._tree = _Node()

    # -- the ViewerWindow interface ------------------------------------
    def send(self, command) -> None:
        """Record one meshcat command (anything with a ``lower()`` giving a command dict)."""
        data = command.lower()
        kind = data["type"]
        path = _split(data.get("path", ""))
        if kind == "delete":
            if not path:
                self._tree = _Node()
            else:
                parent = self._find(path[:-1])
                parent.children.pop(path[-1], None)
            return
        node = self._find(path)
        if kind == "set_object":
            node.object = data
            node.properties = []
        elif kind == "set_transform":
            node.transform = data
        elif kind == "set_property":
            node.properties.append(data)
        elif kind == "set_animation":
            node.animation = data
        else:
            raise SnakePinError(f"OfflineWindow: unsupported meshcat command {kind!r}")

    def get_scene(self, title: str = "snake_pin") -> str:
        """The recorded scene as one self-contained HTML page (see :func:`export_html`)."""
        from .html import _scene_html

        return _scene_html(self.commands(), title=title)

    def open(self):
        """No browser to open: a no-op (there is no server)."""
        return self

    def wait(self) -> str:
        """Nothing to wait for: returns at once."""
        return "ok"

    def connect_zmq(self) -> None:
        """No socket: a no-op."""

    def get_image(self):
        """Not available: there is no browser rendering the scene."""
        raise SnakePinError("an offline meshcat window cannot capture images (no browser)")

    # -- inspection -----------------------------------------------------
    def _find(self, path) -> _Node:
        """The node at ``path``, created (with its parents) if missing."""
        node = self._tree
        for name in path:
            node = node.children.setdefault(name, _Node())
        return node

    def _lookup(self, path) -> _Node | None:
        """The node at ``path``, or None if nothing was recorded there."""
        node = self._tree
        for name in path:
            if name not in node.children:
                return None
            node = node.children[name]
        return node

    def commands(self) -> list[dict]:
        """The recorded command dicts in the order a browser replays them (depth first)."""
        out = []
        for node in self._tree.walk():
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def object(self, path: str) -> dict | None:
        """The ``set_object`` command recorded at ``path`` (e.g. ``"/meshcat/snake"``), or None."""
        node = self._lookup(_split(path))
        return None if node is None else node.object

    def transform(self, path: str) -> np.ndarray | None:
        """The 4x4 homogeneous transform last set at ``path``, or None if never set."""
        node = self._lookup(_split(path))
        if node is None or node.transform is None:
            return None
        # meshcat sends matrix.T.flatten(): column-major, as three.js reads it
        return np.array(node.transform["matrix"], dtype=float).reshape(4, 4).T

    def properties(self, path: str) -> dict:
        """The properties set at ``path``, ``{name: last value}``."""
        node = self._lookup(_split(path))
        if node is None:
            return {}
        return {p["property"]: p["value"] for p in node.properties}

    def animation(self) -> dict | None:
        """The recorded ``set_animation`` command, or None."""
        return self._tree.animation


def offline_visualizer():
    """A ``meshcat.Visualizer`` backed by an :class:`OfflineWindow` (no server, no network).

    Returns:
        The visualizer; its ``window`` attribute is the :class:`OfflineWindow`
        and its ``static_html()`` gives a self-contained page.

    Raises:
        OptionalDependencyError: meshcat is not installed.
    """
    meshcat, _ = _import_meshcat()
    return meshcat.Visualizer(window=OfflineWindow())
