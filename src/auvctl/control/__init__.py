"""The controller API and shared control building blocks (autopilots)."""

from auvctl.control.base import Controller, input_to_action, present

__all__ = ["Controller", "input_to_action", "present"]
