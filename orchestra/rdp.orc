; The default stroke library of the Robotic Drumming Prosthesis (thesis 5.2.1):
; a single hit, the preparation sigmoid, three families of multiple-bounce
; strokes at five dynamic levels (the thesis's 17), a constant-grip stroke and a
; pulse-sustained stroke (19), and four ornaments designed by `drumc design`.  A score gets this orchestra with `orchestra "rdp"` or with no
; orchestra line at all.

; Zildjian Maple Mini-ball (thesis Table 1) on a snare drum.
stick miniball  length=0.39m pivot=0.27m com=0.075m thumb=1cm mass=37.3g
drum  snare     height=7cm restitution=0.86

; The RDP's controller: 1 kHz position commands on a 12-bit encoder scale.
; direction=1: a positive angle (the stick lifted) is a count above zero.  The
; thesis does not give the axis sign; check it on the arm before it plays, and
; give direction=-1 if the motor counts the other way.
controller rdp  rate=1000Hz counts_per_rev=4096 zero=2048 direction=1 integer \
                min_angle=head max_angle=1.2rad max_speed=60rad/s max_accel=5000rad/s² \
                plant="rdp.plant.toml"  ; motor, belt and PID estimates for drumc preview

; One hit: dropped from level, restored right after the first impact (454 samples).
stroke single   stick=miniball drum=snare theta0=0rad length=454smp \
                restore=restore(target=0rad duration=0.3s after=1)

; Preparation: a sigmoid from the drumhead up to level.
stroke prep     model=sigmoid start=head end=0rad length=5000smp

; A template (names starting with _ are not playable): a free drop from rest,
; five seconds long, restored when the bounces die out.
stroke _drop    stick=miniball drum=snare omega0=0rad/s gravity=9.8m/s² length=5000smp

; Dynamic level = starting angle: pp starts below level, f well above it.
family gravity  pp..f from=_drop grip=0 theta0=[-0.20rad, -0.10rad, 0.05rad, 0.25rad, 0.50rad]

; Fig. 26: a light grip, a sudden firm squeeze, then light again; Fig. 27: a firm
; squeeze released to nothing.  Each level's bounce train is longer than the one
; below it, so its grip changes later (0.2, 0.3, 0.4, 0.5, 0.6 s for pp..f): always
; after the first few impacts and while the stick still bounces, so the squeeze
; packs the bounces closer and the release lets them fly longer at every level.
stroke l2h_pp   from=_drop theta0=-0.20rad grip=curve(0s 10, 0.2s 10, 0.3s 150, 0.7s 150, 0.8s 20)
stroke l2h_p    from=_drop theta0=-0.10rad grip=curve(0s 10, 0.3s 10, 0.4s 150, 0.8s 150, 0.9s 20)
stroke l2h_mp   from=_drop theta0=0.05rad  grip=curve(0s 10, 0.4s 10, 0.5s 150, 0.9s 150, 1s 20)
stroke l2h_mf   from=_drop theta0=0.25rad  grip=curve(0s 10, 0.5s 10, 0.6s 150, 1s 150, 1.1s 20)
stroke l2h_f    from=_drop theta0=0.50rad  grip=curve(0s 10, 0.6s 10, 0.7s 150, 1.1s 150, 1.2s 20)

stroke h2l_pp   from=_drop theta0=-0.20rad grip=curve(0s 150, 0.2s 150, 0.25s 0)
stroke h2l_p    from=_drop theta0=-0.10rad grip=curve(0s 150, 0.3s 150, 0.35s 0)
stroke h2l_mp   from=_drop theta0=0.05rad  grip=curve(0s 150, 0.4s 150, 0.45s 0)
stroke h2l_mf   from=_drop theta0=0.25rad  grip=curve(0s 150, 0.5s 150, 0.55s 0)
stroke h2l_f    from=_drop theta0=0.50rad  grip=curve(0s 150, 0.6s 150, 0.65s 0)

; Fig. 25: a constant squeeze compresses the bounce in time.
stroke constant from=_drop theta0=0rad grip=100m/s²

; Fig. 28: finger pulses (square wave, 5 % duty, 0.4 s period, 189 m/s²) sustain the bounce.
stroke pulse    from=_drop theta0=0rad grip=pulse(period=0.4s duty=5% amp=189m/s²)

; Ornaments for one stick, designed by `drumc design` (the command that makes each
; is in its comment; tests/test_design.py designs them again and compares).  Each
; starts low, so its first hit is soft, and its grip pulls on the way down where a
; later hit must be louder than the rebound; a note of one lands on its main hit
; (main_hit) in a score.  flam: a grace 25 ms before the main hit; drag: two graces
; (30 and 25 ms apart) before it; double: two equal hits 80 ms apart (a diddle);
; buzz: a press roll of 8 bounces in 140 ms.

; designed by `drumc design --onsets 0.03,0.055 --speeds 1.2,4.6 --name flam --main-hit 2`
stroke flam stick=miniball drum=snare theta0=-0.244241278rad omega0=0rad/s \
    grip=curve(0s 2.0545, step 0.03s 22.0871, step 0.050419034s 1825.634, step 0.055s 0) \
    restore=restore(target=0rad duration=0.3s after=2) length=405smp main_hit=2

; designed by `drumc design --onsets 0.03,0.06,0.085 --speeds 1.2,1.2,4.6 --name drag --main-hit 3`
stroke drag stick=miniball drum=snare theta0=-0.244241278rad omega0=0rad/s \
    grip=curve(0s 2.0545, step 0.03s 47.5579, step 0.046129032s 90.1803, step 0.06s 22.0871, \
          step 0.080419034s 1825.634, step 0.085s 0) \
    restore=restore(target=0rad duration=0.3s after=3) length=435smp main_hit=3

; designed by `drumc design --onsets 0.1,0.18 --speeds 4,4 --name double`
stroke double stick=miniball drum=snare theta0=-0.061299501rad omega0=0rad/s \
    grip=curve(0s 0.4401, step 0.1s 76.2786, step 0.143010753s 129.0129, step 0.18s 0) \
    restore=restore(target=0rad duration=0.3s after=2) length=530smp main_hit=1

; designed by `drumc design --onsets 0.075,0.095,0.115,0.135,0.155,0.175,0.195,0.215 --speeds 3,-,-,-,-,-,-,- --name buzz`
stroke buzz stick=miniball drum=snare theta0=-0.149338228rad omega0=0rad/s \
    grip=curve(0s 1.0414, step 0.075s 414.2502, step 0.095s 346.0958, step 0.115s 287.4495, \
          step 0.135s 236.9887, step 0.155s 193.5739, step 0.175s 156.2233, step 0.195s 124.0916, \
          step 0.215s 0) \
    restore=restore(target=0rad duration=0.3s after=8) length=565smp main_hit=1
