# flatsight-integration configuration (docs/configuration.md lists every key).
fibres: 200                # fibres across the strip (the paper and the plant: 200)
edge_margin_mm: 10         # strip left out at each edge
interval_m: 2.0            # integration interval along the strip, m
overlap: 0.0               # 0 none, 0.5 the paper's Fig. 4
reference: mean            # reference fibre of eq. (1): shortest | centre | mean
max_gap_m: 0.15            # longest stretch bridged by interpolation (> speed / frame rate)
head_frames: 3             # frames with the strip, of settled width, that make a head
head_width_tolerance_mm: 10 # their widths agree within this (mm)
tail_frames: 10            # frames without the strip that make a tail
strip_id_prefix: strip     # strip ids "strip-1", "strip-2", ... unless the PLC names the strip
zones: 5                   # actuator zones across the strip for zone_iunits (1..64; the PLC's zones)
despike_mm: 3.0            # a fibre this far (mm) from the median of its 9 neighbours is a false point; 0: off
# calibration: /etc/flatsight/calibration.yaml   # the extraction's: the laser plane's angle (or --calibration)
# out_dir: /var/lib/flatsight/strips   # each strip's profiles.csv and map.png (the demo sets --out)
