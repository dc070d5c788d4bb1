; A drum kit for two hands and a kick pedal: three arms, seven drums.
; Every arm is a stick on its own pivot with its own controller block; every
; drum sits at its own height under each arm that reaches it, which sets the
; head angle there: θ_head = −asin(h/x), x the stick's pivot-to-tip distance
; (thesis Eq. 16; e.g. the snare 7 cm under a Mini-ball hand: −0.2623 rad).
; The strokes are those of the RDP library: the arm brings the stick, the
; drum brings its height and restitution.

include "rdp"

; The kick pedal's beater: a short, heavy shaft on the pedal's axle, the same
; rod physics as a stick (Eq. 11, 15) with other numbers.
stick beater    length=0.24m pivot=0.20m com=0.10m thumb=3cm mass=110g

; Drums: restitution, synthesized voice and General MIDI note (channel 10).
; The height here is a default; each arm below gives its own.  The snare is
; rdp's (7 cm, c = 0.86), whose sound is the default: voice=snare note=38.
drum hihat      height=6cm restitution=0.70 voice=hihat_closed note=42
drum hihat_open height=6cm restitution=0.65 voice=hihat_open note=46
drum tom_hi     height=8cm restitution=0.82 voice=tom note=48
drum tom_floor  height=9cm restitution=0.80 voice=floor_tom note=43
drum ride       height=5cm restitution=0.60 voice=ride note=51
drum crash      height=4cm restitution=0.55 voice=crash note=49
drum kick       height=9cm restitution=0.70 voice=kick note=36

; The hands' controllers: the RDP's, with the joint range opened to the
; lowest head they reach (the floor tom).  The pedal's motor is slower.
controller hand  from=rdp min_angle=-0.36rad
controller pedal rate=1000Hz counts_per_rev=4096 zero=2048 direction=1 integer \
                 min_angle=-0.60rad max_angle=0.8rad max_speed=40rad/s max_accel=4000rad/s²

; R: the right hand, over every drum but the kick; L: the left hand, which
; cannot reach the ride; K: the pedal, over the kick.  First drum: the default.
arm R  stick=miniball controller=hand joint=right_hand \
       drums=[snare 7cm, hihat 6cm, hihat_open 6cm, tom_hi 8cm, tom_floor 9cm, ride 5cm, crash 4cm]
arm L  stick=miniball controller=hand joint=left_hand \
       drums=[snare 6.8cm, hihat 5.8cm, hihat_open 5.8cm, tom_hi 8.2cm, tom_floor 9.3cm, crash 4.2cm]
arm K  stick=beater controller=pedal joint=kick_pedal drums=[kick 9cm]

; A quick tap for eighth-note hi-hat and ride patterns: the single hit dropped
; from level, restored faster (about 0.25 s in all; `single` takes 0.45 s).
stroke tap  from=single length=250smp restore=restore(target=0rad duration=0.12s after=1)

; A hard, quick stroke for imported drum tracks (drumc import): the thumb
; drives the stick down at 300 m/s² from any start, and the restore brings it
; back level within 0.1 s of the hit, so one stroke spans about 0.2 s and,
; squeezed, reaches MIDI velocity 127.
stroke hit  from=single length=200smp grip=300m/s² restore=restore(target=0rad duration=0.1s after=1)
; The two grace notes of a drag played by one hand while the other plays the
; main note (the PAS drag rudiments, scores/rudiments/): the library's `drag`
; up to its second grace, restored right after it — two soft bounces 30 ms
; apart (1.2 rad/s, then what the bounce leaves), 150 ms in all.
stroke drag_grace from=drag length=150smp main_hit=1 \
       restore=restore(target=0rad duration=0.08s after=2)
