name: cloud_shape
description: >
  Shape retrieval on a point-cloud file (PLY, PCD, XYZ, CSV), such as a depth or stereo scan of
  a table-top scene: background cut at a depth gap, voxel downsampling, statistical outlier filter, MDL-GMM, whole
  primitives (the table and the objects on it), classifier posterior and covariance matching,
  renders, meshes. Default input: PCL's stereo scan of a mug on a table.
input: ../datasets/pcl_table/table_scene_mug_stereo_textured.pcd
seed: 0
steps:
  - op: read_cloud
    units: m                  # --units overrides
    background_gap: 0.25      # data-derived crop: drop what lies behind the first 25 cm
                              # of depth with no point (on PCL's mug scene the same 139,897
                              # points as its tutorial's pass-through)
    # PCL's tutorial pass-through instead (camera coordinates, z in [0, 1.5] m):
    #   --set read_cloud.crop_min=[-10,-10,0] --set read_cloud.crop_max=[10,10,1.5]
    voxel_size: 0.008         # metres: about 4,000 points from 140,000
  - op: filter_outliers
    method: statistical
    nb_neighbors: 20
    std_ratio: 2.0
  - id: shapes
    op: retrieve_shapes
    k0: 20
    features: extended
    merge:
      tol: 4.0                    # stereo depth noise varies over the scene
      min_fraction: 0.01          # small objects on a large table
      min_cylinder_coverage: 0.2  # one view sees a part of the turn only
      min_sphere_coverage: 0.1
      reject_cones_deg: null      # a mug's base seen with the table looks flared
  - op: render
    name: primitives
    color_by: label
    meshes: true
    views: [iso, front]
    point_size: 3
    up: support                 # a scan's frame is not z-up: up along the table found
  - op: render
    cloud: components
    name: components
    color_by: label
    point_size: 3
    up: support
  - op: export_meshes
    formats: [ply, obj]
  - op: export_cloud
    cloud: points
    name: labelled
    formats: [ply, pcd]
