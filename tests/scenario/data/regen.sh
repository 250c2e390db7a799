# regenerate gcs_planner/scenario/embedded/site-airfield-3uav-v.toml from airfield_zones.geojson
# (tests/scenario/test_site.py checks the embedded file is what this writes)
gcs-planner scenario --zones airfield_zones.geojson --start 47.397742,8.545594 --goal 47.4000804,8.5490381 \
    --formation v:3 --alt 25 --ground-amsl 488 --waypoints 9 --speed-min 6 --speed-max 10 --safety 8 \
    --name site-airfield-3uav-v \
    --description "Made-up airfield (Hardwald, not a real site): 3 copters in V around a U-shaped hangar row, under an approach funnel, over a car park; a stadium with a hole, a prison block, an operating area" \
    -o "${1:-../../../gcs_planner/scenario/embedded/site-airfield-3uav-v.toml}"
