"""The model of a run: scenario, plant and reference model, controllers, robust laws,
signals, noise, model placement, and the conversion of user input."""
