"""Pure perception steps: sensor readings and a pose in, model values out."""
