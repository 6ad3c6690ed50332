"""Lumped rigid-body models of engine-mount systems (SI units inside; no solver imports)."""

from mountopt.model.system import AXES, Body, Element, System

__all__ = ["AXES", "Body", "Element", "System"]
