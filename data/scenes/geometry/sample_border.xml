<?xml version="1.0"?>
<!-- hdrfilm's sample_border: samples are also taken beyond the image's edges, within the
     filter's reach (a wide gaussian here), so bright shapes just outside the frame
     light the edge pixels. Rendering without it differs at the edges. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="border" value="true"/>
    <integrator type="path"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="64"/>
            <integer name="height" value="48"/>
            <boolean name="sample_border" value="$border"/>
            <rfilter type="gaussian"><float name="stddev" value="1.0"/></rfilter>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><translate z="-1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
    </shape>
    <!-- Bright bars just outside the left and top edges, and one across the right edge. -->
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.05" y="1"/><translate x="-1.86" z="0"/></transform>
        <emitter type="area"><rgb name="radiance" value="40, 30, 20"/></emitter>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="1.2" y="0.04"/><translate y="1.39" z="0"/></transform>
        <emitter type="area"><rgb name="radiance" value="20, 30, 40"/></emitter>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.08" y="0.5"/><translate x="1.82" y="-0.4" z="0"/></transform>
        <emitter type="area"><rgb name="radiance" value="30, 40, 20"/></emitter>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.1"/></emitter>
</scene>
