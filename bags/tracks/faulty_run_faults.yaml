# Faults injected into the bag faulty_run (fst-make-bags (fst_ros.sim)).
# t_s: seconds after start_ns of the sample hit (gap: its start); value: nan -,
# absurd_speed m/s, position_jump m (kept to the end), gap length s,
# out_of_order delivery delay s; note: the wrong frame_id.
run: faulty_run
start_ns: 1772469900000000000
faults:
- kind: nan
  topic: /speed
  t_s: 14.014057746
  stamp_ns: 1772469914014057746
  value: 0.0
  note: ''
- kind: nan
  topic: /speed
  t_s: 14.063571574
  stamp_ns: 1772469914063571574
  value: 0.0
  note: ''
- kind: wrong_frame
  topic: /speed
  t_s: 18.014154275
  stamp_ns: 1772469918014154275
  value: 0.0
  note: map
- kind: nan
  topic: /position
  t_s: 22.028815852
  stamp_ns: 1772469922028815852
  value: 0.0
  note: ''
- kind: out_of_order
  topic: /speed
  t_s: 30.013787777
  stamp_ns: 1772469930013787777
  value: 0.152909431
  note: ''
- kind: wrong_frame
  topic: /position
  t_s: 33.028684056
  stamp_ns: 1772469933028684056
  value: 0.0
  note: map
- kind: position_jump
  topic: /position
  t_s: 36.028934289
  stamp_ns: 1772469936028934289
  value: 25.0
  note: ''
- kind: absurd_speed
  topic: /speed
  t_s: 39.013883487
  stamp_ns: 1772469939013883487
  value: 900.0
  note: ''
- kind: nan
  topic: /speed
  t_s: 41.013905492
  stamp_ns: 1772469941013905492
  value: 0.0
  note: ''
- kind: out_of_order
  topic: /position
  t_s: 44.028659046
  stamp_ns: 1772469944028659046
  value: 0.203508241
  note: ''
- kind: nan
  topic: /position
  t_s: 47.528781424
  stamp_ns: 1772469947528781424
  value: 0.0
  note: ''
- kind: gap
  topic: '*'
  t_s: 52.0
  stamp_ns: 1772469952000000000
  value: 2.0
  note: ''
- kind: out_of_order
  topic: /speed
  t_s: 58.013676022
  stamp_ns: 1772469958013676022
  value: 0.153324968
  note: ''
