name: stereo_depth
description: >
  A rectified stereo pair and its rig to a coloured point cloud in the world frame: disparity
  (semi-global matching, LR check, hole filling, median), reprojection with Q, horopter
  segmentation. Input: a folder with the pair and rig.json (default: the PCL street pair).
input: ../datasets/pcl_stereo
steps:
  - op: read_stereo
    left: stereo_left.png
    right: stereo_right.png
    rig: rig.json
    rectify: false          # the PCL pair is rectified already
  - op: disparity
    method: sgbm            # or bm: SAD block matching + median, as in the paper
    num_disparities: 64
  - op: horopter
    fixation_distance_m: 20.0   # parallel rig: no vergence, so give the fixation distance
  - op: stereo_cloud
    output: stereo
    frame: world
    max_depth_m: 100.0
  - op: export_cloud
    cloud: stereo
    formats: [ply]
  - op: export_image
    image: disparity
  - op: export_image
    image: segmented
