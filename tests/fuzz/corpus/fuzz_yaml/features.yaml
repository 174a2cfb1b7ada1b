---
plain: a b c   # comment
single: 'it''s'
double: "tab\there \"q\" \\ \/ nul\0 cr\r nl\n"
nulls: [~, null, Null, NULL, ]
bools: [true, False, TRUE, no]
numbers: [0, -1, +2, 3.5, .5, 1e3, -.inf, .NaN, 0x10, 9223372036854775808, 1e999]
empty_map: {}
empty_seq: []
nested:
  - a
  - - b
    - c
  - key: value
    other: [1, {x: 2, "y z": 3}]
seq_at_parent:
- one
- two
tagged: !custom {k: v}
"quoted key": 1
'single key': 2
multi_line_flow: [1,
  2, 3]
...
