# Laser simulator, two-laser profile: a MiR-like robot with two 270 deg SICK scanners at diagonally
# opposite corners (the front one is the main laser `sensor`, /scan; the back one is in `lasers`,
# /scan_back), interleaved at 12.7 Hz each. config/sim.yaml otherwise (the same areas and agents;
# the robot's footprint is the MiR's). MCAP only: `drow-sim --config config/sim_two_lasers.yaml
# --format mcap`. Units: metres, seconds, radians unless a key says _deg. Ranges written [lo, hi]
# are drawn uniformly per object or per recording.

sensor:                       # the main laser: the front scanner (SICK microScan3-like, as on the MiR), /scan, frame laser
  n_beams: 541                # number of beams (270 deg at 0.5 deg)
  angle_min_deg: 135.0        # angle of beam 0 (REP-103: CCW from x forward); the fan runs from the left
  angle_increment_deg: -0.5   # angle between beams; negative, as the MiR's scanners publish it
  range_min: 0.01             # readings below this are "no return"
  range_max: 29.0             # readings beyond this are "no return"
  rate_hz: 12.7               # scan rate
  stamp_jitter_s: 0.002       # std of the stamp jitter around the nominal period
  mount_height: 0.37          # laser height above floor; the agent and clutter cross-sections are taken at this height
  mount_x: 0.43               # laser position in base_link (forward): the front left corner
  mount_y: 0.24               # laser position in base_link (left)
  mount_yaw_deg: 45.0         # laser yaw in base_link: facing diagonally forward-left
  noise_a: 0.01               # range noise sigma(r) = a + b r: constant part a
  noise_b: 0.004              # range noise sigma(r) = a + b r: per-metre part b
  dropout_p: 0.002            # probability of a random no-return on any hit
  grazing_cos: 0.12           # |cos(incidence)| below which a hit is a grazing hit
  grazing_p: 0.6              # no-return probability of a grazing hit
  mixed_pixel_p: 0.35         # probability that a beam at a depth edge returns a mixed value
  mixed_edge_m: 0.3           # depth jump between neighbouring beams that counts as an edge
  materials:                  # per surface material: no_return_p on a hit, transmit_p = beam passes through
    matte: {no_return_p: 0.0, transmit_p: 0.0}     # painted walls, wood, fabric
    dark: {no_return_p: 0.35, transmit_p: 0.0}     # dark upholstery, black plastic
    shiny: {no_return_p: 0.45, transmit_p: 0.0}    # chrome tubes, polished metal (specular)
    glass: {no_return_p: 0.5, transmit_p: 0.85}    # glazed walls and doors
    spokes: {no_return_p: 0.1, transmit_p: 0.6}    # the spoked part of wheelchair wheels
  veil_p: 0.0                 # probability per depth edge of a veiling trail (points strung between the surfaces)
  veil_beams: 3               # at most this many beams in a veiling trail
  edge_mask_deg: 0.0          # beams within this angle of both ends of the fan always read no return (housing)
  no_return_codes: {inf: 1.0} # how a no-return is written, share per code: inf, nan, zero, above_max, below_min
  no_return_above_m: 0.01     # above_max writes range_max + this (the MiR writes 29.96 / 30 at range_max 29)

robot:                        # the robot carrying the laser (differential drive)
  radius: 0.5                 # footprint radius others keep clear of (the MiR's half diagonal: the corner
                              # scanners, 0.49 m from the centre, stay out of the walls)
  max_speed: 0.6              # m/s
  max_turn_rate: 0.8          # rad/s
  accel: 0.5                  # m/s^2
  turn_accel: 1.5             # rad/s^2
  stop_prob: 0.5              # probability of a stop when a goal is reached
  stop_s: [1.0, 10.0]         # stop duration
  yield_distance: 0.9         # waits while someone is this close ahead
  odometry:                   # wheel odometry written to .odom2 / /odom (scans use the true pose)
    scale_sigma_v: 0.01       # std of the per-recording scale error of the distance travelled
    scale_sigma_w: 0.02       # std of the per-recording scale error of the rotation
    curvature_bias_sigma: 0.01  # std of the per-recording heading drift per metre (rad/m, wheel-size asymmetry)
    noise_ds_per_sqrt_m: 0.02     # random-walk distance noise: std (m) after 1 m travelled (grows with sqrt of distance)
    noise_dth_per_sqrt_rad: 0.03  # random-walk heading noise: std (rad) after turning 1 rad
    noise_dth_per_sqrt_m: 0.005   # random-walk heading noise: std (rad) after 1 m travelled

agents:                       # moving and standing objects (all seen at mount_height)
  wheelchair:
    count: [3, 6]             # number per recording
    speed: [0.4, 0.9]         # preferred speed (m/s)
    turn_rate: 1.2            # max turn rate (rad/s)
    radius: 0.38              # collision radius (walls are kept at this distance)
    static_fraction: 0.3      # share parked for the whole recording
    stop_prob: 0.5            # probability of a stop at a goal
    stop_s: [2.0, 20.0]       # stop duration
  walker:
    count: [3, 5]
    speed: [0.3, 0.7]
    turn_rate: 1.0
    radius: 0.35
    static_fraction: 0.15
    stop_prob: 0.5
    stop_s: [2.0, 15.0]
  person:
    count: [3, 7]
    speed: [0.6, 1.4]
    turn_rate: 3.0
    radius: 0.22
    static_fraction: 0.2      # share standing still for the whole recording
    stop_prob: 0.5
    stop_s: [1.0, 15.0]
  near_robot_goal_p: 0.6      # probability that a new goal is picked near the robot
  near_robot_m: 7.0           # what "near the robot" means
  repulsion_m: 1.0            # agents steer away from others and the robot within this distance
  replan_blocked_s: 2.0       # an agent blocked this long picks a new goal

world:                        # procedural indoor areas of a care facility
  kind_weights: [1.0, 1.0, 2.0]   # relative frequency of corridor, hall, wing (corridor + rooms + hall)
  corridor_length: [16.0, 36.0]
  corridor_width: [1.8, 2.8]
  room_width: [3.2, 4.6]      # along the corridor
  room_depth: [3.6, 5.0]      # away from the corridor
  hall_width: [9.0, 18.0]
  hall_depth: [8.0, 14.0]
  door_width: [1.0, 1.3]      # doorway clear width (care facilities: wheelchair-wide)
  no_room_p: 0.2              # probability that a stretch of corridor wall has no room behind it
  door_leaf_p: 0.6            # probability that a doorway has an open door leaf
  glass_wall_p: 0.3           # probability that a hall wall / corridor end is glazed
  dark_p: 0.25                # probability that upholstery is dark (low reflectivity)
  shiny_p: 0.35               # probability that a chair or trolley has chrome legs
  clutter: 1.0                # multiplier of the amount of furniture
  grid_m: 0.1                 # cell size of the clearance grid
  plan_grid_m: 0.25           # cell size of the path-planning grid
  plan_clearance: 0.4         # clearance from obstacles of planned paths

protocol:                     # DROW annotation protocol
  batch_size: 100             # scans per batch
  scan_every: 5               # every 5th scan of an annotated batch is annotated
  batch_every: 4              # every 4th batch is annotated (5 % of all scans)
  annotate_all: false         # true: annotate every scan (for training)

ground_truth:                 # which objects a scan's ground truth (and annotation) lists
  min_returns: 5              # returns on the object needed to count it as visible (labelled): an annotator
                              # labels a recognisable shape, not 2-4 stray points (at 2, a quarter of the
                              # objects had < 5 returns and the detector found under 10 % of those)
  max_range: 29.95            # centre farther than this is not listed

recording:                    # seed + split fix the scenario (area, agents, robot path): each concern has its own
                              # random stream, so the sensor's geometry and noise settings never change the world
  scans_per_recording: 1000   # --scans N is cut into recordings of this length, one area each
  epoch_s: [1400000000.0, 1500000000.0] # the simulated clock starts at a seed-dependent time in this range
  seq_start: [0, 100000]      # header seq of the first scan, seed-dependent in this range

variety:                      # per-recording variety (all off here: every recording is as above, as drow-sim
                              # always wrote it); config/sim_varied.yaml switches it on. Each part draws from
                              # its own random stream, so the six streams above are never touched.
  sensor:                     # ranges [lo, hi] drawn uniformly per recording; null keeps the `sensor` value
    increment_deg: null       # |angle increment| (deg)
    fov_deg: null             # field of view (deg, centred ahead; 360 = full circle); n_beams follows
    negative_increment_p: 0.0 # share of lasers that publish a negative increment
    range_max: null
    noise_a: null
    noise_b: null
    dropout_p: null
    mixed_pixel_p: null
    veil_p: null
    mount_height: null
    edge_mask_deg: null
    edge_mask_p: 0.0          # share of lasers with masked beams at the fan ends
    no_return_codes: null     # weights of a recording's main no-return code (and of its second code)
    no_return_secondary_share: [0.0, 0.0]  # share of no-returns written with the second code
    no_return_above_m: null
  objects:                    # object variants (probabilities per object)
    walker_three_wheel_p: 0.0     # tri-wheel rollator (one front wheel)
    walker_basket_p: 0.0          # bag/basket under the seat (seen at 0.38-0.55 m)
    wheelchair_scale_p: 0.0       # resized chair: paediatric/narrow to bariatric, long recliners
    wheelchair_width_scale: [0.8, 1.25]
    wheelchair_length_scale: [0.9, 1.3]
    wheelchair_transit_p: 0.0     # transit chair: small rear wheels
    wheelchair_attendant_p: 0.0   # pushed by a caregiver (legs behind the push handles)
    wheelchair_leg_rest_p: 0.0    # elevated leg rests: the occupant's legs stretched forward
    person_legs_together_p: 0.0   # legs touching: one merged cluster
    person_long_coat_p: 0.0       # extra share in a long skirt/coat whose hem is below the laser (one blob)
  clutter:                    # hard negatives
    door_frame_p: 0.0         # a doorway has jambs (leg-like faces at the wall ends)
    poles_per_100m2: 0.0      # drip stands, coat stands, standard lamps

lasers:                       # more lasers on the robot (MCAP only: --format drow refuses them); each is ray-cast in
                              # the same world from its own mount at its own rate and written on its own LaserScan
                              # topic, its mount on /tf_static. Ground truth stays the main laser's (one
                              # /ground_truth/objects per /scan scan, frame laser).
  - topic: /scan_back         # its LaserScan topic (not /scan, /odom, /tf, /tf_static, /ground_truth/*)
    frame_id: back_laser      # header.frame_id of its scans (not laser, base_link, odom)
    mount_x: -0.35            # position in base_link (m, forward): the back right corner
    mount_y: -0.24            # position in base_link (m, left)
    mount_yaw_deg: -135.0     # yaw in base_link (deg, CCW): facing diagonally backward-right
    n_beams: 541              # optional beam geometry, as in `sensor` (unset: the `sensor` value): 270 deg at 0.5 deg
    angle_min_deg: 135.0      # angle of beam 0
    angle_increment_deg: -0.5 # angle between beams (negative, as the MiR publishes it)
    range_max: 29.0           # readings beyond this are "no return"
    rate_hz: 12.7             # scan rate
    offset_s: 0.0394          # its first scan half a period (1 / (2 * 12.7) s) after the front one's: interleaved
                              # noise, materials, height and no-return codes are `sensor`'s
