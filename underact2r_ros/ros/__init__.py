"""The rclpy shells: nodes, harness, bring-up, message and parameter conversion (rclpy lives only here)."""
