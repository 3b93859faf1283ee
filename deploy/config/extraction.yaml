# flatsight-extraction configuration (docs/configuration.md lists every key).
# calibration: the site calibration written by `flatsight calibrate` (the demo passes the
# emulator's true calibration with --calibration instead).
calibration: /etc/flatsight/calibration.yaml
# stripe_params: a YAML file of extraction parameters (docs/extraction.md), including the roll-path
# characterisation; absent: defaults and whole-image search.
# stripe_params: /etc/flatsight/stripe.yaml
queue_depth: 32            # frames waiting for the worker (128 ms at 250 fps; made at start, 1.3 MB each at 1280x1024); beyond, the oldest is dropped (counted)
min_surface_columns: 20    # columns of stripe on the product that make the strip present
min_product_height_mm: 0.2 # product lower than this (median, mm) is the roll path; 0 for foil
edge_smoothing: 0.5        # weight of a new edge measurement in the lateral tracking
