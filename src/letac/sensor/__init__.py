"""letac.sensor: measuring a GelSight-type sensor's appearance on real and simulated frames.

``measure`` holds the array-level figures (lattice, noise, marker shift, imprint, brightness,
squeeze window), ``recording`` groups a data set's frames per material and trial, ``compare``
pairs a real and a simulated recording (``letac sensor compare``). Layer 2: imports
letac.tactile, letac.datasets, letac.physics and layer 0 only.
"""
