"""Thin rclpy nodes around the core: messages <-> core types, parameters, timers, QoS.

The only package that imports rclpy. Each module has a ``main()`` (console script).
"""
