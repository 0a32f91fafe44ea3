"""The simulated vehicle: a pure-numpy plant core and (in node.py) its rclpy wrapper."""

from uuv_plant.plant import PlantParams, derivatives, draw_perturbation, step

__all__ = ["PlantParams", "derivatives", "draw_perturbation", "step"]
