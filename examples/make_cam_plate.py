"""Writes cam_plate.dxf, the example drawing (a closed contour in mm): python make_cam_plate.py.

LINE, ARC, LWPOLYLINE with a bulge and a SPLINE, not all drawn in the contour's direction:
poseopt chains them from the first entity's start, reversing where needed.
"""

import ezdxf

doc = ezdxf.new("R2010")
doc.header["$INSUNITS"] = 4  # mm
msp = doc.modelspace()
msp.add_line((0, 0), (300, 0))  # the path starts here, along +x
msp.add_arc(center=(300, 100), radius=100, start_angle=-90, end_angle=0)  # tangent quarter arc
# up the right side, then a convex arc (bulge) to the top
msp.add_lwpolyline([(400, 100, 0.0), (400, 200, 0.4), (320, 280, 0.0)], format="xyb")
msp.add_line((0, 0), (0, 220))  # drawn upwards: poseopt runs it downwards
msp.add_spline(fit_points=[(320, 280), (250, 300), (150, 260), (60, 280), (0, 220)])
msp.add_text("CAM PLATE 8 MM", dxfattribs={"height": 10}).set_placement((100, 120))
doc.saveas("cam_plate.dxf")
