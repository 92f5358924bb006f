"""Offline analysis of hybrid tests (no rclpy): bags, the reference loop, the sampled-loop
stability model and margins, figures of merit, identification, the emulated response, report text."""
