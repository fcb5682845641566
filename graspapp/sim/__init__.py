"""PyBullet simulation: object catalogue, workcell scene, camera rendering."""
