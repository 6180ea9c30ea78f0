"""Thin rclpy adapters over `tirefriction_ros.core`; the only subpackage that imports rclpy."""
