# The 30-minute recipe pool (dataset_recipe_cpu_30min.yaml: 90 x 20 s over the west part of the arena of
# scene seed 0, the same flights and files) and 10 more minutes flown in three other arenas: the same
# kind of hall built from scene seeds 1, 2 and 3 (other floor mats, tape markings, scuffs and wall
# equipment), 10 x 20 s each over the whole hall. Validation: the pool's four west-arena flights and
# one 10 s flight in each of the three other arenas, so that selection also rewards what carries to a
# place the training flights did not see. The held-out test flights (dataset_heldout_quarter.yaml:
# the east part of the scene-seed-0 arena, and office, outdoor, poster) are in none of these places.
# Copying (or hard-linking) data/recipe_cpu_30min/{train,val} into the output folder first reuses the
# pool's 94 files (same scene, seed, envelope and simulator: they are recognised and not simulated
# again); the 33 new flights cost about 35 core-minutes at quarter resolution.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_variety.yaml --out data/recipe_cpu_variety --workers 2
name: recipe_cpu_variety
description: the 30-minute west-arena recipe pool plus 3 x 10 x 20 s in three other arenas (scene seeds 1-3), with validation flights in each, quarter resolution
resolution: quarter
scene_seed: 0
camera_seed: 0
splits:
  train:
    - scene: arena
      duration_s: 20
      seeds: [1001, 1002, 1003, 1004, 1005, 1006, 1007, 1008, 1009, 1010, 1011, 1012, 1013, 1014, 1015, 1016, 1017, 1018, 1019, 1020, 1021, 1022, 1023, 1024, 1025, 1026, 1027, 1028, 1029, 1030, 1031, 1032, 1033, 1034, 1035, 1036, 1037, 1038, 1039, 1040, 1041, 1042, 1043, 1044, 1045, 1046, 1047, 1048, 1049, 1050, 1051, 1052, 1053, 1054, 1055, 1056, 1057, 1058, 1059, 1060, 1061, 1062, 1063, 1064, 1065, 1066, 1067, 1068, 1069, 1070, 1071, 1072, 1073, 1074, 1075, 1076, 1077, 1078, 1079, 1080, 1081, 1082, 1083, 1084, 1085, 1086, 1087, 1088, 1089, 1090]
      envelope: {centre: [0.0, -1.5], half_extent: [3.0, 1.5]}
    - {scene: arena, scene_seed: 1, duration_s: 20, seeds: [1301, 1302, 1303, 1304, 1305, 1306, 1307, 1308, 1309, 1310]}
    - {scene: arena, scene_seed: 2, duration_s: 20, seeds: [1311, 1312, 1313, 1314, 1315, 1316, 1317, 1318, 1319, 1320]}
    - {scene: arena, scene_seed: 3, duration_s: 20, seeds: [1321, 1322, 1323, 1324, 1325, 1326, 1327, 1328, 1329, 1330]}
  val:
    - scene: arena
      duration_s: 10
      seeds: [1201, 1202, 1203, 1204]
      envelope: {centre: [0.0, -1.5], half_extent: [3.0, 1.5]}
    - {scene: arena, scene_seed: 1, duration_s: 10, seeds: [1401]}
    - {scene: arena, scene_seed: 2, duration_s: 10, seeds: [1402]}
    - {scene: arena, scene_seed: 3, duration_s: 10, seeds: [1403]}
