# A gait: a periodic joint-angle path theta(t), in the chain convention.

uint8 FAMILY_HARMONIC_3LINK = 0   # theta_1 = offset + amplitude*cos(w t - phase/2), theta_2 = offset + amplitude*cos(w t + phase/2)
uint8 FAMILY_TRAVELLING_WAVE = 1  # theta_k = amplitude*sin(w t + k*phase), k = 1..N-1
uint8 FAMILY_HARMONIC = 2         # theta_k = offsets[k] + amplitudes[k]*cos(w t + phases[k])

uint8 family
float64 amplitude         # eps or A [rad] (families 0 and 1)
float64 frequency         # cycles per second [Hz], w = 2*pi*frequency
float64 phase             # phi [rad] (families 0 and 1)
float64 offset            # gamma [rad] (family 0)
float64[] amplitudes      # per-joint amplitudes [rad] (family 2)
float64[] phases          # per-joint phases [rad] (family 2)
float64[] offsets         # per-joint offsets [rad] (family 2)
uint32 ramp_cycles        # whole cycles to ramp the amplitude in and out
uint32 cycles             # cycles at full amplitude, 0 = until stopped
