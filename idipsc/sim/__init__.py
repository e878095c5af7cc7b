"""The hallway world of EVALUATION.md: pymunk physics, social-force humans, controllers, demonstrators."""
