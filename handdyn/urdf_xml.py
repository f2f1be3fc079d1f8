"""URDF documents built with ElementTree: escaped and well formed by construction, laid out the
same way by every generator of handdyn (the packaged hand, its ``tmc2`` variant, the MotionView
hand, a subject's scaled model)."""

from __future__ import annotations

from xml.etree import ElementTree

import numpy as np


def number(value: float, digits: int) -> str:
    """``value`` with ``digits`` significant digits, and no negative zero."""
    text = f"{value:.{digits}g}"
    return "0" if text in ("-0", "0") else text


class UrdfDocument:
    """A ``<robot>`` and its materials, links and joints; :meth:`text` is the file."""

    def __init__(self, name: str, comment: str, digits: int = 10):
        if "--" in comment:
            raise ValueError("an XML comment cannot hold '--'")
        self.root = ElementTree.Element("robot", name=name)
        self.comment, self.digits = comment, digits

    def _numbers(self, values) -> str:
        return " ".join(number(float(v), self.digits) for v in np.ravel(values))

    def _origin(self, parent: ElementTree.Element, xyz, rpy=(0.0, 0.0, 0.0)) -> None:
        ElementTree.SubElement(parent, "origin", xyz=self._numbers(xyz), rpy=self._numbers(rpy))

    def material(self, name: str, rgba) -> None:
        material = ElementTree.SubElement(self.root, "material", name=name)
        ElementTree.SubElement(material, "color", rgba=self._numbers(rgba))

    def link(self, name: str) -> ElementTree.Element:
        return ElementTree.SubElement(self.root, "link", name=name)

    def inertial(self, link: ElementTree.Element, com, mass: float, inertia: np.ndarray) -> None:
        """Mass [kg] at ``com`` [m] (link frame), inertia tensor [kg m^2] about it, link axes."""
        inertial = ElementTree.SubElement(link, "inertial")
        self._origin(inertial, com)
        ElementTree.SubElement(inertial, "mass", value=self._numbers([mass]))
        i = np.asarray(inertia, dtype=float)
        ElementTree.SubElement(inertial, "inertia", {
            key: self._numbers([i[a, b]]) for key, (a, b) in
            (("ixx", (0, 0)), ("ixy", (0, 1)), ("ixz", (0, 2)), ("iyy", (1, 1)), ("iyz", (1, 2)), ("izz", (2, 2)))})

    def visual(self, link: ElementTree.Element, shape: str, size: dict, material: str, xyz, rpy=(0.0, 0.0, 0.0)) -> None:
        """A ``cylinder`` (radius, length), ``sphere`` (radius) or ``box`` (size: 3 values) [m]."""
        visual = ElementTree.SubElement(link, "visual")
        self._origin(visual, xyz, rpy)
        geometry = ElementTree.SubElement(visual, "geometry")
        ElementTree.SubElement(geometry, shape, {key: self._numbers(value) for key, value in size.items()})
        ElementTree.SubElement(visual, "material", name=material)

    def joint(self, name: str, kind: str, parent: str, child: str, xyz, rpy=(0.0, 0.0, 0.0), axis=None,
              limit: tuple[float, float, float, float] | None = None) -> None:
        """``limit``: lower, upper [rad], effort [N m], velocity [rad/s] (revolute joints)."""
        joint = ElementTree.SubElement(self.root, "joint", name=name, type=kind)
        ElementTree.SubElement(joint, "parent", link=parent)
        ElementTree.SubElement(joint, "child", link=child)
        self._origin(joint, xyz, rpy)
        if axis is not None:
            ElementTree.SubElement(joint, "axis", xyz=self._numbers(axis))
        if limit is not None:
            lower, upper, effort, velocity = limit
            ElementTree.SubElement(joint, "limit", lower=self._numbers([lower]), upper=self._numbers([upper]),
                                   effort=self._numbers([effort]), velocity=self._numbers([velocity]))

    def text(self) -> str:
        ElementTree.indent(self.root, "  ")
        return f'<?xml version="1.0"?>\n<!-- {self.comment} -->\n{ElementTree.tostring(self.root, encoding="unicode")}\n'
