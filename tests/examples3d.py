"""Example parameters of every registered 3D shape (real-object sizes, m), shared by the 3D tests."""

SHAPES = {"sphere": {"radius": 0.02}, "cuboid": {"size": [0.03, 0.04, 0.05]},
          "ellipsoid": {"radii": [0.02, 0.025, 0.03]}, "torus": {"major_radius": 0.03, "minor_radius": 0.008},
          "solid_cylinder": {"radius": 0.02, "height": 0.05},
          "hollow_cylinder": {"outer_radius": 0.025, "inner_radius": 0.02, "height": 0.05},
          "dumbbell": {"ball_radius": 0.015, "bar_radius": 0.005, "bar_length": 0.06},
          "bulb": {"ball_radius": 0.02, "neck_radius": 0.008, "neck_length": 0.02},
          "cup": {"outer_radius": 0.03, "wall_thickness": 0.003, "height": 0.06, "bottom_thickness": 0.004}}
