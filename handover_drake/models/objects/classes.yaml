# The household object catalog of handover_drake (hand-written; the meshes and
# the mass properties derived from them are generated next to this file by
# `python -m handover_drake.models.generate`).
#
# Per class:
#   ycb:            the YCB item it stands for, or null
#   mass_kg:        YCB's published mass where the class is a YCB item
#   size_range:     [min, max] uniform scale of an instance (1.0 = the YCB size)
#   standard_part:  the part a person normally holds (paper: "standard grasp area")
#   synonyms:       other names people use for it
#   colours:        colour variants; each maps a colour role to a named colour
#   parts:          part name -> colour role ("main", "accent", or a named colour)
#
# Named colours are defined in `colours` at the bottom.

classes:
  bowl:
    ycb: 024_bowl
    mass_kg: 0.147
    size_range: [0.9, 1.05]
    standard_part: rim
    synonyms: [dish, salad bowl, cereal bowl]
    colours: {red: {main: red}, white: {main: white}, blue: {main: blue}}
    parts: {body: main, rim: main}
  cup:
    ycb: 065-f_cups
    mass_kg: 0.028
    size_range: [0.9, 1.1]
    standard_part: body
    synonyms: [plastic cup, beaker, tumbler, glass]
    colours: {blue: {main: blue}, yellow: {main: yellow}, green: {main: green}}
    parts: {body: main, rim: main}
  mug:
    ycb: 025_mug
    mass_kg: 0.118
    size_range: [0.9, 1.1]
    standard_part: handle
    synonyms: [coffee mug, coffee cup, cup with a handle]
    colours: {red: {main: red}, blue: {main: blue}, white: {main: white}, green: {main: green}}
    parts: {body: main, rim: main, handle: main}
  flashlight:
    ycb: null
    mass_kg: 0.15
    size_range: [0.9, 1.1]
    standard_part: body
    synonyms: [torch, flash light, lamp]
    colours: {red: {main: red}, black: {main: black}, blue: {main: blue}, yellow: {main: yellow}}
    parts: {body: main, head: grey}
  banana:
    ycb: 011_banana
    mass_kg: 0.066
    size_range: [0.9, 1.1]
    standard_part: body
    synonyms: [plantain]
    colours: {yellow: {main: yellow}, green: {main: lime}}
    parts: {body: main, tip: brown}
  power_drill:
    ycb: 035_power_drill
    mass_kg: 0.895
    size_range: [0.9, 1.0]
    standard_part: handle
    synonyms: [drill, electric drill, cordless drill, driver]
    colours: {black: {main: black, accent: teal}, yellow: {main: yellow, accent: black}}
    parts: {handle: main, trigger: grey, body: accent}
  chef_can:
    ycb: 002_master_chef_can
    mass_kg: 0.414
    size_range: [0.9, 1.05]
    standard_part: body
    synonyms: [master chef can, coffee can, can of coffee, tin, large can]
    colours: {blue: {main: blue}, red: {main: red}}
    parts: {body: main, lid: grey}
  fish_can:
    ycb: 007_tuna_fish_can
    mass_kg: 0.171
    size_range: [0.95, 1.1]
    standard_part: body
    synonyms: [tuna can, tuna fish can, tuna, tin of tuna, small can, sardine can]
    colours: {yellow: {main: yellow}, blue: {main: blue}}
    parts: {body: main, lid: grey}
  screwdriver:
    ycb: 043_phillips_screwdriver
    mass_kg: 0.0978
    size_range: [0.9, 1.1]
    standard_part: handle
    synonyms: [screw driver, phillips screwdriver, flathead, driver]
    colours: {red: {main: red}, yellow: {main: yellow}, blue: {main: blue}, black: {main: black}}
    parts: {handle: main, shaft: grey}
  scissors:
    ycb: 037_scissors
    mass_kg: 0.082
    size_range: [0.95, 1.1]
    standard_part: handles
    synonyms: [shears, pair of scissors, clippers]
    colours: {black: {main: black}, orange: {main: orange}, blue: {main: blue}}
    parts: {blades: grey, handles: main}
  pear:
    ycb: 016_pear
    mass_kg: 0.049
    size_range: [0.9, 1.1]
    standard_part: body
    synonyms: [fruit]
    colours: {green: {main: lime}, yellow: {main: yellow}}
    parts: {body: main, stem: brown}
  strawberry:
    ycb: 012_strawberry
    mass_kg: 0.018
    size_range: [0.9, 1.15]
    standard_part: body
    synonyms: [berry]
    colours: {red: {main: red}}
    parts: {body: main, leaves: green}
  small_clamp:
    ycb: 050_medium_clamp
    mass_kg: 0.059
    size_range: [0.95, 1.05]
    standard_part: handles
    synonyms: [clamp, spring clamp, clip]
    colours: {orange: {main: orange}, black: {main: black}, blue: {main: blue}}
    parts: {handles: main, jaws: black}
  medium_clamp:
    ycb: 051_large_clamp
    mass_kg: 0.125
    size_range: [0.95, 1.05]
    standard_part: handles
    synonyms: [clamp, spring clamp, clip]
    colours: {orange: {main: orange}, black: {main: black}, blue: {main: blue}}
    parts: {handles: main, jaws: black}
  large_clamp:
    ycb: 052_extra_large_clamp
    mass_kg: 0.202
    size_range: [0.95, 1.05]
    standard_part: handles
    synonyms: [clamp, spring clamp, big clamp]
    colours: {orange: {main: orange}, black: {main: black}, blue: {main: blue}}
    parts: {handles: main, jaws: black}
  mustard_bottle:
    ycb: 006_mustard_bottle
    mass_kg: 0.603
    size_range: [0.9, 1.05]
    standard_part: body
    synonyms: [mustard, french's mustard, condiment bottle, ketchup bottle, sauce bottle]
    colours: {yellow: {main: yellow, accent: red}, red: {main: red, accent: white}}
    parts: {body: main, cap: accent}
  hammer:
    ycb: 048_hammer
    mass_kg: 0.665
    size_range: [0.9, 1.05]
    standard_part: handle
    synonyms: [mallet, claw hammer]
    colours: {wooden: {main: wood}, black: {main: black}, red: {main: red}}
    parts: {handle: main, head: grey}
  knife:
    ycb: 032_knife
    mass_kg: 0.031
    size_range: [0.9, 1.1]
    standard_part: handle
    synonyms: [kitchen knife, blade, cutter]
    colours: {black: {main: black}, wooden: {main: wood}, red: {main: red}}
    parts: {handle: main, blade: silver}
  frying_pan:
    ycb: 027_skillet
    mass_kg: 0.95
    size_range: [0.85, 1.0]
    standard_part: handle
    synonyms: [pan, skillet, frypan, saucepan]
    colours: {black: {main: black}, red: {main: red}}
    parts: {pan: main, handle: black}
  apple:
    ycb: 013_apple
    mass_kg: 0.068
    size_range: [0.9, 1.1]
    standard_part: body
    synonyms: [fruit]
    colours: {red: {main: red}, green: {main: lime}, yellow: {main: yellow}}
    parts: {body: main, stem: brown}
  orange:
    ycb: 017_orange
    mass_kg: 0.047
    size_range: [0.9, 1.1]
    standard_part: body
    synonyms: [tangerine, mandarin, clementine]
    colours: {orange: {main: orange}}
    parts: {body: main, stem: green}
  lemon:
    ycb: 014_lemon
    mass_kg: 0.029
    size_range: [0.9, 1.1]
    standard_part: body
    synonyms: [lime, citrus]
    colours: {yellow: {main: yellow}, green: {main: lime}}
    parts: {body: main, tip: main}
  spray_bottle:
    ycb: 022_windex_bottle
    mass_kg: 1.022
    size_range: [0.85, 1.0]
    standard_part: trigger
    synonyms: [windex, windex bottle, sprayer, spray, cleaner, cleaning spray, glass cleaner]
    colours: {blue: {main: blue, accent: white}, green: {main: green, accent: white}}
    parts: {bottle: main, head: accent, trigger: accent}
  toy_plane:
    ycb: 072-a_toy_airplane
    mass_kg: 0.1
    size_range: [0.9, 1.1]
    standard_part: body
    synonyms: [plane, airplane, aeroplane, toy airplane, jet]
    colours: {yellow: {main: yellow, accent: red}, blue: {main: blue, accent: white}}
    parts: {body: main, wings: accent, tail: accent}
  spatula:
    ycb: 033_spatula
    mass_kg: 0.0515
    size_range: [0.9, 1.1]
    standard_part: handle
    synonyms: [turner, flipper, egg flipper]
    colours: {black: {main: black}, red: {main: red}}
    parts: {handle: main, blade: grey}

colours:
  red: [0.80, 0.10, 0.10]
  blue: [0.12, 0.30, 0.80]
  green: [0.10, 0.60, 0.20]
  lime: [0.55, 0.80, 0.20]
  yellow: [0.95, 0.80, 0.10]
  orange: [0.95, 0.50, 0.05]
  white: [0.93, 0.93, 0.93]
  black: [0.08, 0.08, 0.08]
  grey: [0.55, 0.55, 0.58]
  silver: [0.75, 0.76, 0.78]
  brown: [0.40, 0.25, 0.10]
  wood: [0.70, 0.50, 0.28]
  teal: [0.05, 0.50, 0.50]
