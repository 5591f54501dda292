"""Thin rclpy adapters, one module per executable; all mathematics lives in ``core``."""

__all__: list[str] = []
